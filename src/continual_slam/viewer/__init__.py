"""The viewer in the browser, on viser: `cslam view RUN` and the live viewer (docs/viewer.md)."""
