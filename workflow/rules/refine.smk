# refine stage rules (stub, filled in by its owner).


def refine_targets():
    return []
