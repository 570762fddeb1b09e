#!/usr/bin/env python3
"""Write a sequence folder (rgb/, depth/, thermal/, the lists, calibration.yaml) as a recorded
bag with iai_kinect2-style topics, through writers independent of rdhslam's reader: Debian's
python3-rosbag for ROS 1 `.bag`, PyPI rosbags for ROS 2 (`.mcap` or `.db3` in a bag folder).

Topics: /kinect2/hd/image_color (or .../compressed), /kinect2/sd/image_depth_rect (or
.../compressedDepth), their camera_info, and the thermal stream on --thermal-topic with its
camera_info. Header stamps are the lists' timestamps, converted from their decimal text so
they are exact; the receive time of each message is its stamp plus a small latency.

Usage: seq2bag.py SEQ OUT --format ros1|mcap|db3 [--colour raw|jpeg|png]
       [--depth 16UC1|32FC1|mono16|compressed] [--loops N] [--frames N] [--compression none|bz2|lz4]
       [--no-camera-info] [--no-thermal] [--rational]
"""

import argparse
import io
import re
import sys
from decimal import Decimal
from pathlib import Path

import numpy as np
from PIL import Image as PilImage

RGB_TOPIC = "/kinect2/hd/image_color"
DEPTH_TOPIC = "/kinect2/sd/image_depth_rect"
RGB_INFO = "/kinect2/hd/camera_info"
DEPTH_INFO = "/kinect2/sd/camera_info"


def read_list(path):
    """(stamp text, relative path) lines of a TUM-style list."""
    out = []
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        stamp, file = line.split()[:2]
        out.append((stamp, file))
    return out


def read_calibration(path):
    """The cameras of an OpenCV FileStorage calibration file: {prefix: (w, h, K, D)}."""
    text = path.read_text()
    def scalar(key):
        m = re.search(rf"^{key}:\s*([-0-9.eE+]+)", text, re.M)
        return float(m.group(1)) if m else None
    def matrix(key):
        m = re.search(rf"^{key}:\s*!!opencv-matrix.*?data:\s*\[(.*?)\]", text, re.M | re.S)
        return [float(v) for v in m.group(1).replace("\n", " ").split(",")] if m else None
    cams = {}
    for prefix in ("rgb", "depth", "thermal"):
        w, h = scalar(f"{prefix}_width"), scalar(f"{prefix}_height")
        if w is None:
            continue
        cams[prefix] = (int(w), int(h), matrix(f"{prefix}_K"), matrix(f"{prefix}_distortion"))
    return cams


def split_stamp(text, offset_ns=0):
    """Exact (sec, nsec) of a decimal stamp plus an offset in nanoseconds."""
    ns = int(Decimal(text) * 1_000_000_000) + offset_ns
    return ns // 1_000_000_000, ns % 1_000_000_000


def png_bytes(array):
    buf = io.BytesIO()
    PilImage.fromarray(array).save(buf, format="PNG")
    return buf.getvalue()


def jpeg_bytes(array):
    buf = io.BytesIO()
    PilImage.fromarray(array).save(buf, format="JPEG", quality=95)
    return buf.getvalue()


class Frames:
    """The messages to write, as plain values: (topic, kind, sec, nsec, payload)."""

    def __init__(self, seq, args):
        self.seq = seq
        self.args = args
        self.cams = read_calibration(seq / "calibration.yaml")
        self.rgb = read_list(seq / "rgb.txt")
        self.depth = read_list(seq / "depth.txt")
        thermal_list = seq / "thermal.txt"
        self.thermal = read_list(thermal_list) if thermal_list.exists() and not args.no_thermal else []
        if args.frames:
            self.rgb, self.depth, self.thermal = (l[: args.frames] for l in (self.rgb, self.depth, self.thermal))
        stamps = [Decimal(s) for s, _ in self.rgb + self.depth + self.thermal]
        # Each loop repeats the sequence shifted by its length plus one frame period.
        self.period_ns = int((max(stamps) - min(stamps) + Decimal("0.0333333")) * 1_000_000_000)

    def messages(self):
        """Messages in receive order, loop after loop."""
        for loop in range(self.args.loops):
            shift = loop * self.period_ns
            items = []
            for stamp, file in self.rgb:
                items.append((Decimal(stamp), "rgb", stamp, file))
            for stamp, file in self.depth:
                items.append((Decimal(stamp), "depth", stamp, file))
            for stamp, file in self.thermal:
                items.append((Decimal(stamp), "thermal", stamp, file))
            items.sort(key=lambda i: (i[0], i[1]))
            for n, (_, kind, stamp, file) in enumerate(items):
                sec, nsec = split_stamp(stamp, shift)
                if not self.args.no_camera_info and kind in ("rgb", "depth", "thermal") and (kind != "thermal" or "thermal" in self.cams):
                    yield (kind + "_info", sec, nsec, None)
                yield (kind, sec, nsec, self.seq / file)


def topic_of(kind, args):
    if kind == "rgb":
        return RGB_TOPIC + ("/compressed" if args.colour != "raw" else "")
    if kind == "depth":
        return DEPTH_TOPIC + ("/compressedDepth" if args.depth == "compressed" else "")
    if kind == "thermal":
        return args.thermal_topic
    if kind == "rgb_info":
        return RGB_INFO
    if kind == "depth_info":
        return DEPTH_INFO
    if kind == "thermal_info":
        return args.thermal_topic.rsplit("/", 1)[0] + "/camera_info"
    raise ValueError(kind)


def payload(kind, path, args, cams):
    """A message's fields as a dict: what both writers fill their message types from."""
    if kind.endswith("_info"):
        w, h, k, d = cams[kind[: -len("_info")]]
        model = "plumb_bob"
        if args.rational:
            model, d = "rational_polynomial", list(d) + [0.0, 0.0, 0.0]
        p = [k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, k[6], k[7], k[8], 0.0]
        return dict(type="CameraInfo", width=w, height=h, model=model, D=list(d), K=list(k),
                    R=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], P=p)
    img = np.array(PilImage.open(path))
    if kind == "rgb":
        if img.ndim == 2:
            img = np.stack([img] * 3, axis=-1)
        img = img[:, :, :3]
        if args.colour == "jpeg":
            return dict(type="CompressedImage", format="bgr8; jpeg compressed bgr8", data=jpeg_bytes(img))
        if args.colour == "png":
            return dict(type="CompressedImage", format="bgr8; png compressed bgr8", data=png_bytes(img))
        # iai_kinect2 publishes bgr8.
        bgr = np.ascontiguousarray(img[:, :, ::-1])
        return dict(type="Image", encoding="bgr8", width=img.shape[1], height=img.shape[0], step=img.shape[1] * 3, data=bgr.tobytes())
    if kind == "depth":
        mm = img.astype(np.uint16)
        if args.depth == "compressed":
            # image_transport's compressedDepth header: format (int32), two float parameters.
            header = np.array([0], dtype="<i4").tobytes() + np.array([0.0, 0.0], dtype="<f4").tobytes()
            return dict(type="CompressedImage", format="16UC1; compressedDepth", data=header + png_bytes(mm))
        if args.depth == "32FC1":
            metres = np.where(mm == 0, np.nan, mm.astype(np.float32) / np.float32(1000.0)).astype("<f4")
            return dict(type="Image", encoding="32FC1", width=mm.shape[1], height=mm.shape[0], step=mm.shape[1] * 4, data=metres.tobytes())
        encoding = "mono16" if args.depth == "mono16" else "16UC1"
        return dict(type="Image", encoding=encoding, width=mm.shape[1], height=mm.shape[0], step=mm.shape[1] * 2, data=mm.astype("<u2").tobytes())
    if kind == "thermal":
        if img.dtype != np.uint8:
            # A 16-bit PNG is radiometric counts: FLIR's GigE drivers publish them as mono16.
            counts = img.astype("<u2")
            return dict(type="Image", encoding="mono16", width=counts.shape[1], height=counts.shape[0], step=counts.shape[1] * 2, data=counts.tobytes())
        grey = img.astype(np.uint8)
        return dict(type="Image", encoding="mono8", width=grey.shape[1], height=grey.shape[0], step=grey.shape[1], data=grey.tobytes())
    raise ValueError(kind)


FRAME_IDS = {"rgb": "kinect2_rgb_optical_frame", "depth": "kinect2_ir_optical_frame", "thermal": "flir_optical_frame"}


def write_ros1(frames, out, args):
    import genpy
    import rosbag
    from sensor_msgs.msg import CameraInfo, CompressedImage, Image
    latency = 3_000_000
    with rosbag.Bag(str(out), "w", compression=args.compression) as bag:
        for kind, sec, nsec, path in frames.messages():
            p = payload(kind, path, args, frames.cams)
            base = kind.replace("_info", "")
            if p["type"] == "CameraInfo":
                m = CameraInfo(height=p["height"], width=p["width"], distortion_model=p["model"], D=p["D"], K=p["K"], R=p["R"], P=p["P"])
            elif p["type"] == "CompressedImage":
                m = CompressedImage(format=p["format"], data=p["data"])
            else:
                m = Image(height=p["height"], width=p["width"], encoding=p["encoding"], is_bigendian=0, step=p["step"], data=p["data"])
            m.header.stamp = genpy.Time(sec, nsec)
            m.header.frame_id = FRAME_IDS[base]
            t = genpy.Time(sec, nsec) + genpy.Duration(0, latency)
            bag.write(topic_of(kind, args), m, t)


def write_ros2(frames, out, args, plugin):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Image, CompressedImage, CameraInfo = T["sensor_msgs/msg/Image"], T["sensor_msgs/msg/CompressedImage"], T["sensor_msgs/msg/CameraInfo"]
    Roi = T["sensor_msgs/msg/RegionOfInterest"]
    storage = StoragePlugin.MCAP if plugin == "mcap" else StoragePlugin.SQLITE3
    latency = 3_000_000
    with Writer(out, version=8, storage_plugin=storage) as w:
        conns = {}
        for kind, sec, nsec, path in frames.messages():
            p = payload(kind, path, args, frames.cams)
            base = kind.replace("_info", "")
            header = Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=FRAME_IDS[base])
            if p["type"] == "CameraInfo":
                m = CameraInfo(header=header, height=p["height"], width=p["width"], distortion_model=p["model"],
                               d=np.array(p["D"], dtype=np.float64), k=np.array(p["K"], dtype=np.float64),
                               r=np.array(p["R"], dtype=np.float64), p=np.array(p["P"], dtype=np.float64),
                               binning_x=0, binning_y=0, roi=Roi(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
            elif p["type"] == "CompressedImage":
                m = CompressedImage(header=header, format=p["format"], data=np.frombuffer(p["data"], dtype=np.uint8))
            else:
                m = Image(header=header, height=p["height"], width=p["width"], encoding=p["encoding"], is_bigendian=0,
                          step=p["step"], data=np.frombuffer(p["data"], dtype=np.uint8))
            topic = topic_of(kind, args)
            if topic not in conns:
                conns[topic] = w.add_connection(topic, m.__msgtype__, typestore=store)
            stamp_ns = sec * 1_000_000_000 + nsec + latency
            w.write(conns[topic], stamp_ns, store.serialize_cdr(m, m.__msgtype__))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("seq", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--format", choices=["ros1", "mcap", "db3"], required=True)
    ap.add_argument("--colour", choices=["raw", "jpeg", "png"], default="raw")
    ap.add_argument("--depth", choices=["16UC1", "32FC1", "mono16", "compressed"], default="16UC1",
                    help="mono16 writes depth without a unit, which readers must refuse")
    ap.add_argument("--thermal-topic", default="/thermal/image_raw")
    ap.add_argument("--no-thermal", action="store_true")
    ap.add_argument("--no-camera-info", action="store_true")
    ap.add_argument("--rational", action="store_true", help="CameraInfo as rational_polynomial")
    ap.add_argument("--loops", type=int, default=1, help="repeat the frames N times, later stamps")
    ap.add_argument("--frames", type=int, default=0, help="only the first N entries of each list")
    ap.add_argument("--compression", choices=["none", "bz2", "lz4"], default="none", help="ROS 1 chunks")
    args = ap.parse_args()
    if args.out.exists():
        sys.exit(f"seq2bag: {args.out} exists already")
    frames = Frames(args.seq, args)
    if args.format == "ros1":
        write_ros1(frames, args.out, args)
    else:
        write_ros2(frames, args.out, args, args.format)


if __name__ == "__main__":
    main()
