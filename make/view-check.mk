# view-check: replay a recording in rerun's web viewer in headless Chromium and save viewer.png beside it.
# Included from the Makefile. Needs chromium and chromedriver (Debian: apt-get install chromium chromium-driver).
# RRD=path picks the recording (default: the newest under runs/); VIEW_TIMEOUT=S the wait (software WebGL: ~1-2 min).
.PHONY: view-check
VIEW_TIMEOUT ?= 240

view-check: $(STAMP) ## Replay the newest recording in headless Chromium, screenshot it (RRD=..., needs chromium)
	@command -v chromium >/dev/null && command -v chromedriver >/dev/null || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing chromium and chromium-driver (Debian packages)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver; \
	  else echo "view-check needs chromium and chromedriver: apt-get install chromium chromium-driver" >&2; exit 2; fi; }
	$(PY) -m gaitlab.tools.viewcheck $(RRD) --timeout $(VIEW_TIMEOUT)
