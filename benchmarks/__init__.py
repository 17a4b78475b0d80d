"""Speed measurements, run on demand (not tests); each writes its numbers into results/performance/ and its
tables into docs/performance.md. The science is in studies/."""
