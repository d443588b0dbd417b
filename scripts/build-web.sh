#!/usr/bin/env bash
# Builds the 3-D view's bundle from web/ with npm (`npm ci && npm run build`) into
# gcs/web/static/, package data of gcs.web (a wheel built afterwards carries it).
# The Makefile runs this when web/'s sources are newer than gcs/web/static/.stamp. Without npm it
# says so and succeeds: `swarmgcs view` then serves a page saying the bundle was not built.
set -euo pipefail
cd "$(dirname "$0")/../web"
if ! command -v npm >/dev/null 2>&1; then
    echo "web: npm not found; skipping the 3-D view's bundle (swarmgcs view will say it is not built)" >&2
    exit 0
fi
npm ci --no-audit --no-fund --loglevel=error
npm run --silent build
touch ../gcs/web/static/.stamp
