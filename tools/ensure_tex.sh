#!/usr/bin/env bash
# Make sure TeX Live (Debian packages) is installed; install it when running as root.
set -euo pipefail
PKGS="latexmk lmodern texlive-latex-recommended texlive-latex-extra texlive-fonts-recommended texlive-science"
if command -v latexmk >/dev/null 2>&1 && kpsewhich booktabs.sty >/dev/null 2>&1 && kpsewhich cleveref.sty >/dev/null 2>&1 && kpsewhich lmodern.sty >/dev/null 2>&1 \
   && kpsewhich siunitx.sty >/dev/null 2>&1 && kpsewhich animate.sty >/dev/null 2>&1 && kpsewhich placeins.sty >/dev/null 2>&1 \
   && kpsewhich natbib.sty >/dev/null 2>&1 && command -v bibtex >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
  echo "Installing TeX Live from Debian's packages: $PKGS"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq $PKGS >/dev/null
else
  echo "TeX Live is missing. Install it with:" >&2
  echo "  sudo apt-get install -y $PKGS" >&2
  exit 1
fi
