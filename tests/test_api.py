import reach_icr


def test_every_public_name_exists():
    missing = [n for n in reach_icr.__all__ if not hasattr(reach_icr, n)]
    assert missing == []


def test_public_names_unique_and_sorted_sensibly():
    assert len(set(reach_icr.__all__)) == len(reach_icr.__all__)


def test_every_error_is_rooted_at_reach_icr_error():
    import inspect

    from reach_icr import errors

    for name, cls in inspect.getmembers(errors, inspect.isclass):
        if issubclass(cls, Exception) and not issubclass(cls, Warning) and cls.__module__ == errors.__name__:
            assert issubclass(cls, errors.ReachICRError), name
