"""The study: its config (schema, TOML, fingerprint), its planning (the optimizer runs and
their searches), its folder (the one reader of config.toml), the runner that fills it, the
CSV files it writes and the sensitivity sweeps around its bests. Importing the package
loads nothing that simulates."""
