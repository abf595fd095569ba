"""Fixtures of the data tests: a small real-world dataset in Ge et al. 2019's layout (ge2019_fixture)."""

import pytest

from ge2019_fixture import write_ge2019_fixture


@pytest.fixture(scope="session")
def ge2019_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("real_world_testset")
    return root, write_ge2019_fixture(root)
