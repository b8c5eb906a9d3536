"""solvers: one interface for neural-dynamics and conventional QP solvers.

Not implemented yet: the solver registry, Z-RNN, IE-RNN, the exact KKT solver and the QP
backends arrive with issue 3. Nothing here solves anything today.
"""
