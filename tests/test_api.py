import pru_upr


def _isort_key(name: str) -> tuple[int, str]:
    # constants first, then classes, then functions and dunders (ruff RUF022 "isort-style")
    if name.isupper():
        return (0, name)
    if name[0].isupper():
        return (1, name)
    return (2, name)


def test_all_is_sorted_and_defined():
    assert list(pru_upr.__all__) == sorted(pru_upr.__all__, key=_isort_key)
    assert len(set(pru_upr.__all__)) == len(pru_upr.__all__)
    for name in pru_upr.__all__:
        assert hasattr(pru_upr, name), name


def test_exception_tree():
    for cls in (pru_upr.WorkspaceError, pru_upr.SingularityError, pru_upr.ParameterError, pru_upr.InputError):
        assert issubclass(cls, pru_upr.PruUprError)
        assert issubclass(cls, ValueError)
