"""The nodes' hot paths, one compiled call per message: the CDR bytes and the node's state in,
the output's bytes and a code out (see :mod:`formation_control.core.hot_path.compiled`)."""
