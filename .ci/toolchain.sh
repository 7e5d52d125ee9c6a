#!/usr/bin/env bash
# The toolchain of rust-toolchain.toml, without a download: if rustup has
# that version only under another name (the machine's "stable"), link the
# pinned name to it.
pinned=$(sed -n 's/^channel = "\(.*\)"/\1/p' rust-toolchain.toml)
if command -v rustup >/dev/null 2>&1 && ! rustup toolchain list | grep -q "^$pinned"; then
    stable=$(RUSTUP_TOOLCHAIN=stable rustc --version 2>/dev/null || true)
    case "$stable" in
    "rustc $pinned "*)
        host=$(RUSTUP_TOOLCHAIN=stable rustc -vV | sed -n 's/^host: //p')
        sysroot=$(RUSTUP_TOOLCHAIN=stable rustc --print sysroot)
        ln -s "$sysroot" "${RUSTUP_HOME:-$HOME/.rustup}/toolchains/$pinned-$host"
        echo "linked toolchain $pinned-$host -> $sysroot (the installed stable is $pinned)"
        ;;
    *) echo "rust-toolchain.toml pins $pinned; installed stable: ${stable:-none} (rustup may download $pinned)" ;;
    esac
fi
