import os
import shutil

import pytest
from studio_testing import CHROMIUM, free_port, relaxed_defaults


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    from studio.app import StudioApp

    studio = StudioApp(
        port=free_port(),
        debounce_s=0.005,
        settings=relaxed_defaults(),
        data_dir=tmp_path_factory.mktemp("data"),
    )
    assert studio.wait_idle(180)
    yield studio
    studio.stop()


@pytest.fixture(scope="module")
def chromium():
    """Path of Debian's Chromium; skip (or fail under CHEETAH_REQUIRE_BROWSER=1) without it."""
    if not (os.path.exists(CHROMIUM) and shutil.which(CHROMIUM)):
        reason = f"{CHROMIUM} is missing (apt-get install -y chromium)"
        if os.environ.get("CHEETAH_REQUIRE_BROWSER") == "1":
            pytest.fail(f"CHEETAH_REQUIRE_BROWSER=1 but {reason}")
        pytest.skip(reason)
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        if os.environ.get("CHEETAH_REQUIRE_BROWSER") == "1":
            pytest.fail("CHEETAH_REQUIRE_BROWSER=1 but playwright is not installed")
        pytest.skip("playwright is not installed")
    return CHROMIUM
