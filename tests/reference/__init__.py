"""Reference solvers the tests compare the workbench against (not shipped)."""
