"""placeholder package docstring"""
