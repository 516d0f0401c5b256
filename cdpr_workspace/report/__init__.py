"""What the front ends print, write and send: the JSON documents of every
result (documents) and the figures and CSV files (plotting)."""
