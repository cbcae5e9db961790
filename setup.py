"""ament_python's build script: the install-space files (data_files) colcon and ``ros2``
look for, and the solver kernels compiled at install time.  Everything else (metadata,
dependencies, entry points) is in pyproject.toml."""
import os
import shutil
import subprocess
import sys
from glob import glob
from pathlib import Path

from setuptools import setup
from setuptools.command.install import install

PACKAGE = 'softarm_ros'
KERNELS = Path('softarm_model', '_kernels')


class InstallWithKernels(install):
    """``install`` (what ``colcon build`` runs), then the numba kernel cache into the
    install space: the source tree's cache files are copied (numba reads only those whose
    stamp matches the installed kernels) and ``softarm_model.warm_up()`` runs once against
    the installed package, compiling what the copy did not bring (minutes, once), so the
    installed node's first estimate comes in seconds.  ``SOFTARM_COMPILE_AT_INSTALL=0``
    skips it; a wheel build (bdist) never carries a machine's cache; a failure only warns
    (the node compiles at its first start instead, and says so)."""

    def run(self):
        super().run()
        if os.environ.get('SOFTARM_COMPILE_AT_INSTALL', '1') == '0' or 'bdist' in str(
                self.root or ''):
            return
        dest = Path(self.install_lib) / KERNELS
        if not dest.is_dir():
            return
        src = Path(__file__).resolve().parent / KERNELS / '__pycache__'
        if src.is_dir() and src.resolve() != (dest / '__pycache__').resolve():
            (dest / '__pycache__').mkdir(exist_ok=True)
            for f in list(src.glob('*.nbi')) + list(src.glob('*.nbc')):
                shutil.copy2(f, dest / '__pycache__' / f.name)
        print('softarm: preparing the solver kernels in the install space '
              '(compiling what is missing: about 3 minutes on a first build)', flush=True)
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [self.install_lib] + [p for p in os.environ.get('PYTHONPATH', '').split(
                os.pathsep) if p]))
        try:
            # cwd: the install space, so that `import` finds the installed package (a
            # source tree in the working directory would come first on sys.path).
            res = subprocess.run([sys.executable, '-c', 'import softarm_model as sm; '
                                  'print(f"softarm: kernels ready in {sm.warm_up():.1f} s '
                                  '({sm.__file__})")'],
                                 env=env, cwd=self.install_lib, capture_output=True,
                                 text=True, timeout=1800)
            print(res.stdout.strip() or res.stderr.strip()[-400:], flush=True)
        except (OSError, subprocess.SubprocessError) as err:
            print(f'softarm: WARNING: kernels not prepared at install ({err}); the node '
                  'compiles them at its first start', flush=True)


setup(
    cmdclass={'install': InstallWithKernels},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/arms', glob('config/arms/*.yaml')),
        ('share/' + PACKAGE + '/config/foxglove', glob('config/foxglove/*.json')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
        ('share/' + PACKAGE + '/rviz', glob('rviz/*.rviz')),
    ],
)
