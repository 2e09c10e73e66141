"""The offline team engine, metrics and plots."""
