# Figures: each rebuilt from metrics and raw logs alone.


def figure_targets():
    return []
