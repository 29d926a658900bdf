"""Side-by-side comparison of TLGC with DMP, ProMP and GMM/GMR, and TLGC's speed.

Run ``./benchmarks/run`` (or ``python -m benchmarks.compare --out out/benchmarks``);
see ``benchmarks/README.md``. The demonstration-space metric
(:mod:`benchmarks.compare.demo_space`) needs only numpy; the baselines need the
project's ``baselines`` extra. ``python -m benchmarks.compare.orientation``
compares full poses with movement_primitives' CartesianDMP.
"""
