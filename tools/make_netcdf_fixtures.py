#!/usr/bin/env python3
"""Make the small NetCDF fixtures of the gridded-forcing reader, and their independent reference.

Reads the raw files in ../shared/data with netCDF4-python (netcdf-c/HDF5), writes subsets into
tests/fixtures/netcdf/, and records values read here, with the decoded times, in reference.csv.
The Rust tests read the fixtures (and, when ../shared is present, the raw files) with
netcdf-reader and compare with reference.csv.

    pip install netCDF4 numpy
    python3 tools/make_netcdf_fixtures.py ../shared/data
"""

import csv
import sys
from pathlib import Path

import netCDF4 as nc
import numpy as np

DATA = Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/data")
OUT = Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "netcdf"
OUT.mkdir(parents=True, exist_ok=True)

ERA5 = DATA / "era5-sample" / "era5_1deg_20260325-31_N50.nc"
FNOC = DATA / "fnoc-winds" / "monthly_navy_winds.cdf"


def copy_attrs(src, dst, skip=("_FillValue",)):
    for a in src.ncattrs():
        if a not in skip:
            dst.setncattr(a, src.getncattr(a))


def era5_subset(path):
    src = nc.Dataset(ERA5)
    lat = src["latitude"][:]
    keep_lat = np.where(lat >= 76.0)[0]
    keep_t = [0, 1]
    dst = nc.Dataset(path, "w", format="NETCDF4")
    dst.title = "sphice test fixture: a subset of " + ERA5.name + " (ERA5, CC-BY 4.0, ECMWF)"
    dst.createDimension("time", None)  # unlimited, so the variables are chunked
    dst.createDimension("latitude", len(keep_lat))
    dst.createDimension("longitude", src.dimensions["longitude"].size)
    t = dst.createVariable("time", "i8", ("time",))
    copy_attrs(src["time"], t)
    t[:] = src["time"][keep_t]
    la = dst.createVariable("latitude", "f8", ("latitude",))
    la.units = "degrees_north"
    la[:] = lat[keep_lat]
    lo = dst.createVariable("longitude", "f8", ("longitude",))
    lo.units = "degrees_east"
    lo[:] = src["longitude"][:]
    for name in ["msl", "u10", "v10"]:
        v = dst.createVariable(
            name, "f4", ("time", "latitude", "longitude"), zlib=True, shuffle=True, complevel=4,
            fill_value=np.float32(np.nan),
        )
        copy_attrs(src[name], v)
        v[:] = src[name][keep_t][:, keep_lat, :]
    # The same pressure in hPa, packed as int16 (CF scale_factor/add_offset), as CDS often ships it.
    p = dst.createVariable(
        "msl_hpa", "i2", ("time", "latitude", "longitude"), zlib=True, fill_value=np.int16(-32767)
    )
    p.set_auto_maskandscale(True)
    p.scale_factor = np.float32(0.01)
    p.add_offset = np.float32(1000.0)
    p.units = "hPa"
    p.long_name = "Mean sea level pressure (hPa, packed)"
    p[:] = src["msl"][keep_t][:, keep_lat, :] / 100.0
    dst.close()
    src.close()


def fnoc_subset(path):
    src = nc.Dataset(FNOC)
    lat = src["FNOCY"][:]
    keep_lat = np.where(lat >= 60.0)[0]
    keep_t = [0, 1, 2]
    dst = nc.Dataset(path, "w", format="NETCDF3_CLASSIC")
    copy_attrs(src, dst)
    dst.createDimension("FNOCX", src.dimensions["FNOCX"].size)
    dst.createDimension("FNOCY", len(keep_lat))
    dst.createDimension("TIME", None)
    for name, dims, data in [
        ("FNOCX", ("FNOCX",), src["FNOCX"][:]),
        ("FNOCY", ("FNOCY",), lat[keep_lat]),
        ("TIME", ("TIME",), src["TIME"][keep_t]),
    ]:
        v = dst.createVariable(name, "f8", dims)
        copy_attrs(src[name], v)
        v[:] = data
    for name in ["UWND", "VWND"]:
        v = dst.createVariable(name, "f4", ("TIME", "FNOCY", "FNOCX"), fill_value=np.float32(-99.9))
        copy_attrs(src[name], v)
        v[:] = src[name][keep_t][:, keep_lat, :]
    dst.close()
    src.close()


def siconc_synthetic(path):
    """A synthetic ERA5-like sea-ice cover: A = 0.5 + 0.02 (lat - 80), missing (NaN) south of 72N,
    and the same field in percent. Linear in latitude, so interpolation to cells is exact."""
    lat = np.arange(90.0, 69.5, -1.0)
    lon = np.arange(0.0, 360.0, 1.0)
    dst = nc.Dataset(path, "w", format="NETCDF4")
    dst.title = "sphice test fixture: synthetic sea-ice cover, linear in latitude"
    dst.createDimension("valid_time", 1)
    dst.createDimension("latitude", len(lat))
    dst.createDimension("longitude", len(lon))
    t = dst.createVariable("valid_time", "i8", ("valid_time",))
    t.units = "seconds since 1970-01-01"
    t.calendar = "proleptic_gregorian"
    t[:] = [1704067200]  # 2024-01-01T00:00:00
    dst.createVariable("latitude", "f8", ("latitude",))[:] = lat
    dst["latitude"].units = "degrees_north"
    dst.createVariable("longitude", "f8", ("longitude",))[:] = lon
    dst["longitude"].units = "degrees_east"
    a = 0.5 + 0.02 * (lat - 80.0)
    a = np.where(lat < 72.0, np.nan, a)
    field = np.repeat(a[:, None], len(lon), axis=1)[None, :, :]
    v = dst.createVariable("siconc", "f4", ("valid_time", "latitude", "longitude"), zlib=True,
                           fill_value=np.float32(np.nan))
    v.units = "(0 - 1)"
    v[:] = field
    v = dst.createVariable("ci_percent", "f4", ("valid_time", "latitude", "longitude"),
                           fill_value=np.float32(-999.0))
    v.units = "%"
    v[:] = np.where(np.isnan(field), -999.0, 100.0 * field)
    dst.close()


def reference(rows, path, label, names, lat_name, lon_name, time_name, picks):
    d = nc.Dataset(path)
    t = d[time_name]
    dates = nc.num2date(t[:], t.units, getattr(t, "calendar", "standard"))
    lat = d[lat_name][:]
    lon = d[lon_name][:]
    for name in names:
        v = d[name]
        for (k, j, i) in picks:
            rows.append(
                [label, name, k, dates[k].strftime("%Y-%m-%dT%H:%M:%S"), float(lat[j]),
                 float(lon[i]), repr(float(v[k, j, i]))]
            )
    d.close()


def main():
    era5 = OUT / "era5_subset.nc"
    fnoc = OUT / "fnoc_subset.nc"
    era5_subset(era5)
    fnoc_subset(fnoc)
    siconc_synthetic(OUT / "siconc_synthetic.nc")
    rows = []
    # (time index, lat index, lon index) in the subset; the raw files share these lat/lon values
    reference(rows, era5, "era5", ["msl", "u10", "v10", "msl_hpa"], "latitude", "longitude",
              "time", [(0, 0, 0), (0, 4, 37), (1, 9, 181), (1, 14, 359), (0, 14, 270)])
    reference(rows, fnoc, "fnoc", ["UWND", "VWND"], "FNOCY", "FNOCX", "TIME",
              [(0, 12, 0), (0, 3, 17), (1, 8, 100), (2, 0, 143), (2, 6, 60)])
    with open(OUT / "reference.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["file", "var", "time_index", "time", "lat", "lon", "value"])
        w.writerows(rows)
    print(f"wrote {era5} ({era5.stat().st_size} B), {fnoc} ({fnoc.stat().st_size} B), "
          f"{len(rows)} reference values; netCDF4 {nc.__version__}, "
          f"netcdf-c {nc.__netcdf4libversion__}, HDF5 {nc.__hdf5libversion__}")


if __name__ == "__main__":
    main()
