"""Screenshots of every dashboard page, on the tests' sample league, into docs/screenshots/.

    python tests/dashboard/screenshots.py

Needs what the browser tests need (Debian's chromium and chromium-driver, selenium).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from arboids.league.api import Settings, create_app
from arboids.league.services import leagues
from dashboard_harness import TOKEN, build_demo_league, build_tiny_league, chromium, serving
from selenium.webdriver.common.keys import Keys
from selenium.webdriver.support.wait import WebDriverWait

OUT = Path(__file__).resolve().parents[2] / "docs" / "screenshots"
SHOTS = {  # file name -> page
    "leagues": "/",
    "league": "/ui/demo",
    "pool": "/ui/demo/pool",
    "member": "/ui/demo/members/defender-p0-2000",
    "ratings": "/ui/demo/ratings",
    "matrix": "/ui/demo/matrix",
    "episode": "/ui/demo/episode/boids/apf?seed=0",
}
WIDTH = 1280


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch) / "leagues"
        build_demo_league(root)
        build_tiny_league(root)
        with serving(create_app(Settings(root=root, token=TOKEN))) as url, chromium(WIDTH) as driver:
            for name, path in SHOTS.items():
                _viewport(driver, 400)
                driver.get(url + path)
                if name == "episode":  # its last step and outcome, not wherever it is playing
                    WebDriverWait(driver, 30).until(
                        lambda d: d.find_element("id", "episode-step").is_enabled())
                    driver.find_element("id", "episode-step").send_keys(Keys.END)
                # The whole page: the viewport grows to the document's height.
                _viewport(driver, driver.execute_script(
                    "return document.documentElement.scrollHeight"))
                driver.save_screenshot(str(OUT / f"{name}.png"))
                print(OUT / f"{name}.png")
        leagues.close_databases()


def _viewport(driver, height: int) -> None:
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
        "width": WIDTH, "height": height, "deviceScaleFactor": 1, "mobile": False})


if __name__ == "__main__":
    main()
