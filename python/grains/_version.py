"""The package's version, in one place (the modules below the package's facade read it here)."""

__version__ = "0.1.0"

#: The test bed's physics version (``grains.testbed.BED_MODEL``): bumped when the grain model,
#: the settling, the contact settings or the probing change. Kept here, below every layer, so that a
#: calibration can name and compare it without importing the test bed.
TESTBED_MODEL = 6
