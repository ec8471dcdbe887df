# SPDX-License-Identifier: Apache-2.0
# bench: Google Benchmark programs (each with its baseline in the same run) and fuzz targets.
