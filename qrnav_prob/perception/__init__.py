"""Perception: QR decoding, sign payload grammar, sign geometry, debounce, rendering."""
