"""Plot functions: each draws on an axes it is given and returns it; none calls show()."""
