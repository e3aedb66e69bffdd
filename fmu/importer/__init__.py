"""FMU import: any FMI 2.0 / 3.0 FMU as a block of a :mod:`blocks` diagram."""
