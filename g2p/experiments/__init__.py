"""Experiments: from config to runs (spec), and the stages that execute them."""
