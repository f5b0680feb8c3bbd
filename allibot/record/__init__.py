"""The record: what ``result.json`` holds, and how it is read and written."""
