"""Constrained odd-polynomial fits of C_Y(beta), C_l(beta), C_n(beta) (cvxpy), per alpha or
jointly over alpha, and their conversion into the limit-cycle predictor's inputs."""
