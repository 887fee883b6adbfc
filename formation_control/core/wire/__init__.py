"""The bytes of a message: CDR fields read and written by functions numba compiles into the
nodes' hot paths."""
