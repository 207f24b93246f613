"""The vehicle plant FMU: C sources in ``fmu/src``, build and Python-side helpers here."""
