"""formation_control: formation control of differential-drive robots with input saturation."""
__version__ = '0.1.0'
