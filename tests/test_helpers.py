"""The tests' one rule for optional tools (tests/helpers.py ``require``)."""

from __future__ import annotations

import json
import sys

import pytest

from tests.helpers import REQUIRE_ALL, require


def test_a_present_tool_is_returned(monkeypatch):
    monkeypatch.setenv(REQUIRE_ALL, "1")
    assert require("json") is json
    assert str(require("python", sys.executable)) == sys.executable


@pytest.mark.parametrize(
    "tool,path", [("epuck_no_such_package", None), ("chromium", "/nonexistent/chromium")]
)
def test_a_missing_tool_skips_locally_and_fails_under_require_all(monkeypatch, tool, path):
    monkeypatch.delenv(REQUIRE_ALL, raising=False)
    with pytest.raises(pytest.skip.Exception, match=f"{tool} is missing"):
        require(tool, path)
    monkeypatch.setenv(REQUIRE_ALL, "1")
    with pytest.raises(pytest.fail.Exception, match=f"{tool} is missing.*{REQUIRE_ALL}=1"):
        require(tool, path)


def test_the_skip_names_the_install_command(monkeypatch):
    monkeypatch.delenv(REQUIRE_ALL, raising=False)
    with pytest.raises(pytest.skip.Exception, match=r"apt-get install chromium chromium-driver"):
        require("chromedriver", "/nonexistent/chromedriver")
