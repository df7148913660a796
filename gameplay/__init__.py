"""Game-play for cooperative vision-and-dialog navigation: the environment, rules, metrics,
tournaments and the ``gameplay`` command line. Importing it never imports torch or ``agents``."""

__version__ = "0.1.0"
