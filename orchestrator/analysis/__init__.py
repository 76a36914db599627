"""Analysis of simulated designs: telemetry numbers, the rider's summary, `simulate`'s look at
one design, tunings read from saved results and `compare`'s scoring of them."""
