"""Analysis (paper Secs. 7-8): error statistics, tables, figures, evaluation, the separation experiment."""
