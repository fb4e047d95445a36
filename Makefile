# Thin wrappers over ./dev, which does the set-up itself.
.PHONY: setup demo test sanitize bench
setup: ; ./dev setup
demo:  ; ./dev demo
test:  ; ./dev test
sanitize: ; ./dev sanitize
bench: ; ./dev bench
