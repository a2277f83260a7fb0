"""Analyses of trained models and datasets: held-out diagnostics, the MARS latent analysis and
the encoder probe."""
