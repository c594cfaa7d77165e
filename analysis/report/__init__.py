"""Reporting results: tables, the report document and its figures (plots: each draws on an axes it is given)."""
