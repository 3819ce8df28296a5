"""coverage-opt: where a set of cameras inside a patient's abdomen should look next."""
__version__ = "0.1.0"
