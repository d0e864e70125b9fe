"""Screenshot of a run's report.html in headless Chromium (docs/img/report.png), optionally after a
click on one grid cell.

Usage: python scripts/tools/report_screenshot.py RUN_DIR/report.html --out docs/img/report.png
           [--click OBJECT_ID,METHOD] [--size 1400x900]
Needs Debian's chromium and chromium-driver and selenium (pip install -e '.[dev]').
"""

from __future__ import annotations

import argparse
from pathlib import Path

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("page", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--click", default=None, metavar="OBJECT_ID,METHOD")
    parser.add_argument("--size", default="1400x900", metavar="WxH")
    parser.add_argument("--scroll-to", default=None, metavar="ELEMENT_ID")
    args = parser.parse_args()
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars"):
        options.add_argument(arg)
    options.add_argument(f"--window-size={args.size.replace('x', ',')}")
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    try:
        driver.get(args.page.resolve().as_uri())
        if args.click:
            object_id, method = args.click.split(",", 1)
            selector = f"#grid td.cell[data-object='{object_id}'][data-method='{method}']"
            driver.find_element(By.CSS_SELECTOR, selector).click()
        if args.scroll_to:
            driver.execute_script(
                "document.getElementById(arguments[0]).scrollIntoView()", args.scroll_to
            )
        driver.save_screenshot(str(args.out))
    finally:
        driver.quit()
    print(args.out)


if __name__ == "__main__":
    main()
