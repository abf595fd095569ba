import eqcheck
import eqhand


def test_versions_are_strings():
    assert eqcheck.__version__.count(".") == 2
    assert eqhand.__version__.count(".") == 2
