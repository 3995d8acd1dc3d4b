"""The slow pure-Python oracle of the compiled physics step (tests only)."""
