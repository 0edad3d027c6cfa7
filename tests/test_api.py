"""The public API: explicit, sorted, importable."""

import fbl_pin


def isort_key(name: str) -> tuple[int, str]:
    """The order ruff's RUF022 keeps: CONSTANTS, then Classes, then functions."""
    return (0 if name.isupper() else 1 if name[0].isupper() else 2, name)


def test_all_is_sorted_and_importable():
    assert list(fbl_pin.__all__) == sorted(fbl_pin.__all__, key=isort_key)
    for name in fbl_pin.__all__:
        assert hasattr(fbl_pin, name), name


def test_every_error_is_an_fbl_error():
    public = [getattr(fbl_pin, name) for name in fbl_pin.__all__]
    errors = [item for item in public if isinstance(item, type) and issubclass(item, Exception)]
    assert len(errors) >= 9
    assert all(issubclass(error, fbl_pin.FblError) for error in errors)
