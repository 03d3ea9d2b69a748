"""`rdsr-infer serve` as Python's own HTTP client sees it: `urllib` sends a
whole request body before it reads a byte of the answer, so a server that
answers 413 and closes the connection while the body is still coming leaves
it with "broken pipe" instead of the status. The server reads and drops the
rest of an over-limit body first (docs/serve.md), so urllib gets the 413
and its JSON."""

import json
import urllib.error
import urllib.request

import pytest

from test_serve_browser import start_server


@pytest.fixture
def server():
    p, url = start_server("--method", "inflate", "--max-body-mb", "0.2", "--quiet")
    yield url
    p.kill()
    p.wait()


def test_urllib_reads_the_413_of_a_20_mb_body(server):
    body = bytes(20_000_000)
    req = urllib.request.Request(server + "api/reconstruct", data=body, headers={"Content-Type": "image/png"})
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(req, timeout=60)
    assert e.value.code == 413
    answer = json.loads(e.value.read())
    assert answer["status"] == 413 and "above this server's limit of 200000 bytes" in answer["error"], answer
    # The server goes on.
    with urllib.request.urlopen(server + "api/health", timeout=10) as r:
        assert r.status == 200
