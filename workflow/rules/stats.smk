# stats stage rules (stub, filled in by its owner).


def stats_targets():
    return []
