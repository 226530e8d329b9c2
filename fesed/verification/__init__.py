"""Known answers: the analytic reference of each case (references.py), the manufactured
solution of the FEM fluid (manufactured.py), and the hard-case suite (hard_cases.py)."""
