# report stage rules (stub, filled in by its owner).


def report_targets():
    return []
