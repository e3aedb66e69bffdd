"""The compiled paths: a diagram's fused step generated as C by CasADi, looped over steps (and over runs)
in C, compiled with the system compiler and cached on disk."""

from ..backend import require_casadi

require_casadi("blocks.compiled (simulate(..., fused=True), batch_simulate, sweeps with executor='batch')")
