"""The paper's Table 2 (Yuksel et al. 2012, "Performance Results for the Mesh-based and
Yarn-level Relaxation Implementations"; dual Intel Xeon X5690 @ 3.46 GHz, 48 GB), as data:
row -> (stitch mesh faces, control points, mesh relaxation seconds, yarn relaxation seconds
per step, yarn relaxation steps, yarn relaxation total seconds). The paper gives the times
as "~ 5 min." and "7 hours"; they are kept in seconds."""

MIN, HOUR = 60.0, 3600.0

TABLE2: dict[str, tuple[int, int, float, float, int, float]] = {
    "Sweater (Fig.1)": (21_568, 407_746, 5 * MIN, 8 * MIN, 50, 7 * HOUR),
    "Dress 1 (Fig.17a)": (60_560, 1_134_597, 6 * MIN, 10 * MIN, 50, 9 * HOUR),
    "Dress 2 (Fig.17b)": (65_732, 1_194_833, 6 * MIN, 13 * MIN, 50, 11 * HOUR),
    "Glove (Fig.18)": (5_373, 88_196, 1 * MIN, 1 * MIN, 50, 1 * HOUR),
    "Tea Cozy (Fig.19)": (10_220, 208_506, 1 * MIN, 2 * MIN, 50, 2 * HOUR),
    "Poncho (Fig.20)": (9_976, 166_882, 1 * MIN, 1 * MIN, 50, 1 * HOUR),
    "Alien 1 (Fig.21a)": (13_440, 209_170, 3 * MIN, 2 * MIN, 50, 2 * HOUR),
    "Alien 2 (Fig.21b)": (13_440, 213_856, 3 * MIN, 4 * MIN, 500, 33 * HOUR),
    "Sheep (Fig.22)": (52_916, 1_094_173, 6 * MIN, 13 * MIN, 100, 21 * HOUR),
}
