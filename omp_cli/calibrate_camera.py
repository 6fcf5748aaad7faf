"""
``omp-calibrate-camera``: the camera's mount pose (and K, D) from images of a chessboard.

    omp-calibrate-camera floor.png --board 9x6 --square 0.02 --board-pose 0.1 -0.08 0.0
        (--camera-info ost.yaml | --intrinsics held*.png | --config FILE) --out camera.yaml

IMAGE: one or more images of the board lying flat on the floor under the platform, at
``--board-pose``: its origin corner's base_link x, y [m] and the yaw of its x axis [rad] (the
board frame: omp_perception.calibration). K and D come from ``--camera-info`` (a camera_info
YAML, as ROS's camera_calibration writes it), from ``--intrinsics`` (three or more images of
the board held in different poses; the floor images join the fit) or from ``--config`` (a
parameters file of a pinhole camera, e.g. an earlier calibration). Writes FILE, a parameters
file of the camera's calibration (camera.model pinhole, its size, K, D, mount pose and
read-out) to give after the others, and prints the mount pose and the floor reprojection
error. A missing or unreadable image, an image in which the board is not found, images of
different sizes, a bad option or an existing FILE: one error line, exit status 2, nothing
written.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import re
import sys

from omp_cli.api.command import (
    add_out_file, checked_file, checked_parameter, command, finite, Parser, positive)
from omp_control.config import load_config, write_parameters
from omp_control.errors import ConfigError
from omp_perception.calibration import (
    Board, calibrate_intrinsics, calibrate_mount, find_corners, parameters, read_camera_info,
    read_image)
from omp_perception.camera import CameraParams

MIN_INTRINSICS_VIEWS = 3  # [1] images of the held board calibrateCamera needs at least
MIN_SPREAD = math.radians(10.0)  # [rad] the views' boards must differ by in tilt, at least


def board_size(text: str) -> tuple[int, int]:
    """Return --board's COLSxROWS inner corners (one even, one odd)."""
    match = re.fullmatch(r'(\d+)x(\d+)', text.strip())
    if not match:
        raise argparse.ArgumentTypeError(f'must be COLSxROWS (inner corners, 9x6), got {text!r}')
    cols, rows = int(match[1]), int(match[2])
    try:
        Board(cols, rows, 1.0)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return cols, rows


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-calibrate-camera', description=__doc__.split('\n\n')[0])
    parser.add_argument('images', nargs='+', metavar='IMAGE',
                        help='image(s) of the board flat on the floor at --board-pose (PNG, JPEG)')
    parser.add_argument('--board', type=board_size, required=True, metavar='COLSxROWS',
                        help="inner corners along the board's x and y (one count even, the "
                        'other odd)')
    parser.add_argument('--square', type=positive, required=True, metavar='M',
                        help='side of a square [m]')
    parser.add_argument('--board-pose', type=finite, nargs=3, required=True,
                        metavar=('X', 'Y', 'YAW'),
                        help="the board origin's base_link x, y [m] and its x axis's yaw [rad]")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--camera-info', metavar='YAML',
                        help='K and D from a camera_info YAML (plumb_bob)')
    source.add_argument('--intrinsics', nargs='+', metavar='IMAGE',
                        help=f'K and D from {MIN_INTRINSICS_VIEWS} or more images of the board '
                        'held in different poses (after the IMAGEs)')
    source.add_argument('--config', action='append', metavar='FILE',
                        help='K and D from parameters files (a pinhole camera.model); repeat '
                        'to override (later wins)')
    parser.add_argument('--mirrored', action='store_true',
                        help='the camera reads its columns out in reverse (camera.mirrored)')
    add_out_file(parser, 'parameters file to write')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return command('omp-calibrate-camera', lambda: calibrate(args))


def _views(paths: list[str], field: str, board: Board, camera: CameraParams) -> list:
    """Return the board's corners in each image, or a ConfigError naming the image at fault."""
    views = []
    for path in paths:
        image = read_image(path, field)
        if image.shape != (camera.height, camera.width):
            raise ConfigError(field, f'{path} is {image.shape[1]}x{image.shape[0]} px, the '
                                     f'camera {camera.width}x{camera.height}')
        corners = find_corners(image, board, camera.flipped)
        if corners is None:
            raise ConfigError(field, f'no {board.cols}x{board.rows} chessboard found in {path}')
        views.append(corners)
    return views


def calibrate(args) -> int:
    out = checked_file('--out', Path(args.out), args.overwrite)
    board = Board(*args.board, args.square)
    params = load_config(args.config or []).params
    height, width = read_image(args.images[0], 'IMAGE').shape
    if args.camera_info:
        info_width, info_height, k, d = read_camera_info(args.camera_info, '--camera-info')
        if (info_width, info_height) != (width, height):
            raise ConfigError('--camera-info', f'{args.camera_info} is of a {info_width}x'
                                               f'{info_height} px camera, the images '
                                               f'{width}x{height}')
        params.update({'camera.K': k, 'camera.D': d})
    elif args.config and (params['camera.model'] != 'pinhole'
                          or (params['camera.width'], params['camera.height']) != (width, height)):
        raise ConfigError('--config', f"not a pinhole camera of the images' {width}x{height} px")
    params.update({'camera.model': 'pinhole', 'camera.width': width, 'camera.height': height,
                   'camera.mirrored': args.mirrored})
    if args.intrinsics and len(args.intrinsics) < MIN_INTRINSICS_VIEWS:
        raise ConfigError('--intrinsics', f'needs {MIN_INTRINSICS_VIEWS} images or more, got '
                                          f'{len(args.intrinsics)}')
    camera = CameraParams.from_params(params)
    floor = _views(args.images, 'IMAGE', board, camera)
    said = []
    if args.intrinsics:
        held = _views(args.intrinsics, '--intrinsics', board, camera)
        fit = calibrate_intrinsics(held + floor, board, camera)
        if fit.spread < MIN_SPREAD:
            raise ConfigError('--intrinsics', 'the boards lie within '
                                              f'{math.degrees(MIN_SPREAD):g} deg of parallel '
                                              'in every image: hold them tilted different ways')
        camera = CameraParams.from_params(
            {**params, 'camera.K': list(fit.K), 'camera.D': list(fit.D)})
        said.append(f'intrinsics: fx {fit.K[0]:.2f} px, fy {fit.K[1]:.2f} px, cx {fit.K[2]:.2f} '
                    f'px, cy {fit.K[3]:.2f} px, D ' + ', '.join(f'{v:.5f}' for v in fit.D)
                    + f' ({len(held) + len(floor)} images, {fit.rms:.3f} px RMS)')
    mount = calibrate_mount(floor, board, tuple(args.board_pose), camera)
    calibrated = {name: checked_parameter(name, name, value)
                  for name, value in parameters(mount.camera).items()}
    x, y, z, roll, pitch, yaw = mount.camera.pose
    said.append(f'mount pose: x {1e3 * x:.2f} mm, y {1e3 * y:.2f} mm, z {1e3 * z:.2f} mm, '
                f'roll {math.degrees(roll):.3f} deg, pitch {math.degrees(pitch):.3f} deg, '
                f'yaw {math.degrees(yaw):.3f} deg ({math.degrees(mount.tilt):.3f} deg from '
                'straight down)')
    said.append(f'floor reprojection error: {mount.rms_mm:.3f} mm RMS, {mount.max_mm:.3f} mm '
                f'max over {mount.floor_errors.size} corners')
    out.parent.mkdir(parents=True, exist_ok=True)
    write_parameters(out, calibrated, header=(
        f'omp-calibrate-camera: a {board.cols}x{board.rows} board of {1e3 * board.square:g} mm '
        f'squares at x {args.board_pose[0]:g} m, y {args.board_pose[1]:g} m, yaw '
        f'{args.board_pose[2]:g} rad; floor reprojection error {mount.rms_mm:.3f} mm RMS\n'
        'Give it after the other parameters files.'))
    print('\n'.join(said + [f'wrote {out}']))
    return 0


if __name__ == '__main__':
    sys.exit(main())
