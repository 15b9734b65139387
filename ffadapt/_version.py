"""The version of ffadapt (read by the build from here, and by ffadapt at run time)."""

__version__ = "0.3.0.dev0"
