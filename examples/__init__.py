"""Examples of using hydroarm from Python: each runs as ``python examples/NAME.py`` (tests/test_examples.py
runs them all).

A package, so a controller in here is named ``examples.custom_pd:JointPD`` from the repository's
root folder (``hydroarm run paper-sim-sine --controller examples.custom_pd:JointPD``).
"""
