"""Build ROS 2 interface packages from their .msg files into a venv, without CMake or colcon.

The ROS 2 Jazzy wheels on PyPI carry the whole rosidl tool chain but no build system. This does
what `rosidl_generate_interfaces` does for the C and Python type supports rclpy uses: the .msg
files are translated to .idl, the C, Python, C type support, Fast DDS and introspection sources
are generated, compiled with gcc/g++ and installed where the wheels put their own packages:

- `<venv>/lib/lib<pkg>__rosidl_{generator_c,generator_py,typesupport_c,typesupport_fastrtps_c,
  typesupport_introspection_c}.so` (the wheels' libraries have no RPATH; the venv's bootstrap
  starts Python with `<venv>/lib` on LD_LIBRARY_PATH, which is how the type supports find
  each other);
- `<venv>/lib/python3.11/site-packages/<pkg>/` (the Python messages and their three extension
  modules);
- `<venv>/share/<pkg>/` (package.xml, the .msg, .idl and type description .json files, whose
  RIHS01 hashes the recorder writes) and the ament index entries.

    python build_in_venv.py bldc_interfaces            # this package, from ./msg
    python build_in_venv.py --if-missing venv_only/tf2_msgs   # only if `import tf2_msgs` fails

A package already importable from outside the venv (a full ROS install) is never shadowed:
with --if-missing it is left alone. Run with the venv's Python.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib.util
import io
import json
import logging
import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

# The type supports rclpy needs (it loads the C one, which finds the others by name).
TYPESUPPORTS = ('rosidl_typesupport_fastrtps_c', 'rosidl_typesupport_introspection_c')
DEBIAN_PACKAGES = 'gcc g++ python3.11-dev'


class BuildError(RuntimeError):
    pass


def messages(source: pathlib.Path) -> list[pathlib.Path]:
    found = sorted((source / 'msg').glob('*.msg'))
    if not found:
        raise BuildError(f'no .msg files in {source / "msg"}')
    return found


def check_tools() -> None:
    """One clear line when a compiler or the Python headers are missing."""
    missing = [tool for tool in ('gcc', 'g++') if shutil.which(tool) is None]
    if not (pathlib.Path(sysconfig.get_paths()['include']) / 'Python.h').is_file():
        missing.append('the Python headers (Python.h)')
    if missing:
        raise BuildError(f'building the interface packages needs {" and ".join(missing)}: '
                         f'on Debian, apt-get install {DEBIAN_PACKAGES}')


def generate(package: str, source: pathlib.Path, prefix: pathlib.Path, out: pathlib.Path
             ) -> list[str]:
    """Translate and generate every source into `out`; the interface files (msg/X.idl)."""
    os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join(
        p for p in (str(prefix), os.environ.get('AMENT_PREFIX_PATH', '')) if p)
    logging.disable(logging.WARNING)   # each rosidl wheel registers its extensions twice
    import rosidl_parser.parser
    # Every generator parses every .idl again (lark, about 0.3 s a file): once is enough.
    rosidl_parser.parser.parse_idl_string = functools.lru_cache(maxsize=None)(
        rosidl_parser.parser.parse_idl_string)
    from rosidl_adapter.msg import convert_msg_to_idl
    from rosidl_generator_c.cli import GenerateC
    from rosidl_generator_py.cli import GeneratePython
    from rosidl_typesupport_c.cli import GenerateCTypesupport
    from rosidl_typesupport_fastrtps_c.cli import GenerateFastRTPSCTypesupport
    from rosidl_typesupport_introspection_c.cli import GenerateIntrospectionCTypesupport

    idl_dir = out / 'idl'
    interfaces = []
    for msg in messages(source):
        with contextlib.redirect_stdout(io.StringIO()):        # a line per file
            idl = convert_msg_to_idl(source, package, pathlib.Path('msg') / msg.name,
                                     idl_dir / 'msg')
        interfaces.append(f'{idl_dir}:msg/{idl.name}')
    include = [str(prefix / 'share')]
    generators = (
        ('c', GenerateC('c')),
        ('py', GeneratePython('py', typesupport_implementations=['rosidl_typesupport_c',
                                                                 *TYPESUPPORTS])),
        ('typesupport_c', GenerateCTypesupport('c', typesupport_implementations=list(
            TYPESUPPORTS))),
        ('typesupport_fastrtps_c', GenerateFastRTPSCTypesupport('fastrtps_c')),
        ('typesupport_introspection_c', GenerateIntrospectionCTypesupport('introspection_c')),
    )
    for name, generator in generators:
        generator.generate(package, interfaces, include, out / name / package)
    return [f'msg/{pathlib.Path(i.split(":", 1)[1]).name}' for i in interfaces]


def referenced_packages(package: str, out: pathlib.Path) -> list[str]:
    """The packages whose types these messages use, directly or not (their libraries are
    linked), read from the generated type descriptions."""
    found: list[str] = []
    for path in sorted((out / 'c' / package / 'msg').glob('*.json')):
        data = json.loads(path.read_text())
        for ref in data['type_description_msg']['referenced_type_descriptions']:
            pkg = ref['type_name'].split('/', 1)[0]
            if pkg != package and pkg not in found:
                found.append(pkg)
    return found


def compile_all(package: str, out: pathlib.Path, prefix: pathlib.Path, deps: list[str],
                lib: pathlib.Path, py: pathlib.Path) -> None:
    """The five libraries, then the three Python extension modules. The sources of a library
    are compiled as one unit where their names allow (the Fast DDS sources: 1.5 s for 15
    messages, against 0.8 s each apart, most of it the same headers parsed again); the
    generated C sources, whose descriptions share static names, one by one in parallel."""
    import numpy
    include = [f'-I{prefix / "include"}'] + [f'-I{d}' for d in sorted(
        (prefix / 'include').iterdir()) if d.is_dir()] + [
        f'-I{out / "c"}', f'-I{out / "typesupport_fastrtps_c"}',
        f'-I{out / "typesupport_introspection_c"}', f'-I{numpy.get_include()}',
        f'-I{sysconfig.get_paths()["include"]}']
    strict = ['-Wl,--no-undefined']          # Python's symbols are the interpreter's at load
    runtime = ['-lrosidl_runtime_c', '-lrcutils']
    objects = out / 'objects'
    objects.mkdir()

    def of(kind: str) -> list[str]:
        return [f'-l{dep}__{kind}' for dep in deps]

    def run(command: list[str], what: str) -> None:
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode:
            raise BuildError(f'compiling {package} ({what}) failed:\n{done.stderr[-4000:]}')

    def sources(where: str, pattern: str) -> list[pathlib.Path]:
        return sorted((out / where).glob(pattern))

    def unity(name: str, files: list[pathlib.Path]) -> list[pathlib.Path]:
        whole = objects / f'{name}{files[0].suffix}'
        whole.write_text(''.join(f'#include "{f}"\n' for f in files))
        return [whole]

    def build(pool: ThreadPoolExecutor, name: str, files: list[pathlib.Path], libs: list[str],
              target: pathlib.Path) -> None:
        compiler = 'g++' if files[0].suffix == '.cpp' else 'gcc'
        done = [objects / f'{name}.{k}.o' for k in range(len(files))]
        for future in [pool.submit(run, [compiler, '-c', '-fPIC', '-O1', '-w', *include,
                                         str(f), '-o', str(o)], f'{name}: {f.name}')
                       for f, o in zip(files, done, strict=True)]:
            future.result()
        run([compiler, '-shared', *map(str, done), '-o', str(target), f'-L{prefix / "lib"}',
             f'-L{lib}', *libs], name)

    detail = f'{package}/msg/detail'
    with ThreadPoolExecutor(max_workers=max(os.cpu_count() or 1, 2)) as pool:
        build(pool, 'rosidl_generator_c', sources(f'c/{detail}', '*.c'),
              [*strict, *of('rosidl_generator_c'), *runtime],
              lib / f'lib{package}__rosidl_generator_c.so')
        generated_c = f'-l{package}__rosidl_generator_c'
        libraries = {
            'rosidl_typesupport_introspection_c': (
                sources(f'typesupport_introspection_c/{detail}', '*.c'),
                [*strict, generated_c, *of('rosidl_typesupport_introspection_c'),
                 *of('rosidl_generator_c'), '-lrosidl_typesupport_introspection_c', *runtime]),
            'rosidl_typesupport_fastrtps_c': (
                sources(f'typesupport_fastrtps_c/{detail}', '*.cpp'),
                [*strict, generated_c, *of('rosidl_typesupport_fastrtps_c'),
                 *of('rosidl_generator_c'), '-lrosidl_typesupport_fastrtps_c',
                 '-lrosidl_typesupport_fastrtps_cpp', '-lfastcdr', '-lrmw',
                 '-lrosidl_dynamic_typesupport', *runtime]),
            'rosidl_typesupport_c': (
                sources(f'typesupport_c/{package}/msg', '*.cpp'),
                [*strict, generated_c, '-lrosidl_typesupport_c', *runtime]),
            'rosidl_generator_py': (
                sources(f'py/{package}/msg', '*_s.c'),
                [generated_c, f'-l{package}__rosidl_typesupport_c',
                 *of('rosidl_generator_py'), *of('rosidl_generator_c'), *runtime]),
        }
        python = libraries.pop('rosidl_generator_py')     # needs the C type support
        with ThreadPoolExecutor(max_workers=len(libraries)) as each:
            for future in [each.submit(build, pool, name, unity(name, files), libs,
                                       lib / f'lib{package}__{name}.so')
                           for name, (files, libs) in libraries.items()]:
                future.result()
        build(pool, 'rosidl_generator_py', unity('rosidl_generator_py', python[0]), python[1],
              lib / f'lib{package}__rosidl_generator_py.so')
        with ThreadPoolExecutor(max_workers=1 + len(TYPESUPPORTS)) as each:
            for future in [each.submit(
                    build, pool, f'python_{support}',
                    [out / 'py' / package / f'_{package}_s.ep.{support}.c'],
                    [f'-l{package}__rosidl_generator_py', f'-l{package}__{support}',
                     generated_c, *runtime], py / f'{package}_s__{support}.so')
                    for support in ('rosidl_typesupport_c', *TYPESUPPORTS)]:
                future.result()


def install(package: str, source: pathlib.Path, out: pathlib.Path, prefix: pathlib.Path,
            site: pathlib.Path, py: pathlib.Path, interfaces: list[str], deps: list[str]) -> None:
    """The Python package beside the compiled modules, the share directory and the index."""
    shutil.copytree(out / 'py' / package / 'msg', py / 'msg')
    (py / '__init__.py').write_text('')
    share = prefix / 'share' / package
    if share.exists():
        shutil.rmtree(share)
    (share / 'msg').mkdir(parents=True)
    for msg in messages(source):
        shutil.copy2(msg, share / 'msg' / msg.name)
    for path in (out / 'idl' / 'msg').glob('*.idl'):
        shutil.copy2(path, share / 'msg' / path.name)
    for path in (out / 'c' / package / 'msg').glob('*.json'):
        shutil.copy2(path, share / 'msg' / path.name)
    if (source / 'package.xml').is_file():
        shutil.copy2(source / 'package.xml', share / 'package.xml')
    index = prefix / 'share' / 'ament_index' / 'resource_index'
    entries = {'packages': '', 'rosidl_interfaces': ''.join(
        f'{i}\n{i.removesuffix(".idl")}.msg\n' for i in interfaces),
        'package_run_dependencies': ';'.join([*deps, 'rosidl_default_runtime'])}
    for kind, text in entries.items():
        (index / kind).mkdir(parents=True, exist_ok=True)
        (index / kind / package).write_text(text)


def build_package(source: pathlib.Path, prefix: pathlib.Path) -> float:
    """Generate, compile and install the package in `source` (named as its directory) into
    the venv at `prefix`; the seconds it took."""
    start = time.monotonic()
    package = source.name
    check_tools()
    site = pathlib.Path(sysconfig.get_paths()['purelib'])
    lib = prefix / 'lib'
    with tempfile.TemporaryDirectory(prefix=f'build-{package}-') as tmp:
        out = pathlib.Path(tmp)
        interfaces = generate(package, source, prefix, out)
        deps = referenced_packages(package, out)
        staged = out / 'stage' / package           # moved in place once all of it compiled
        staged.mkdir(parents=True)
        for old in lib.glob(f'lib{package}__rosidl_*.so'):
            old.unlink()
        compile_all(package, out, prefix, deps, lib, staged)
        target = site / package
        if target.exists():
            shutil.rmtree(target)
        install(package, source, out, prefix, site, staged, interfaces, deps)
        shutil.move(str(staged), str(target))
    return time.monotonic() - start


def importable_elsewhere(package: str, prefix: pathlib.Path) -> bool:
    """The package imports from outside this venv (a full ROS install): never shadow it."""
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        return False
    return not pathlib.Path(spec.origin).resolve().is_relative_to(prefix.resolve())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('sources', nargs='+', type=pathlib.Path,
                    help='package directories (named as the package), each with msg/*.msg')
    ap.add_argument('--if-missing', action='store_true',
                    help='leave a package alone that imports from outside the venv')
    args = ap.parse_args(argv)
    prefix = pathlib.Path(sys.prefix)
    try:
        for source in args.sources:
            source = source.resolve()
            if args.if_missing and importable_elsewhere(source.name, prefix):
                print(f'{source.name}: already installed outside the venv, not built')
                continue
            seconds = build_package(source, prefix)
            print(f'{source.name}: {len(messages(source))} messages built into {prefix} in '
                  f'{seconds:.1f} s')
    except BuildError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
