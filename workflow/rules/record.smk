# record stage rules (stub, filled in by its owner).


def record_targets():
    return []
