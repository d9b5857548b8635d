from setuptools import find_packages, setup

package_name = "rospo_estimator"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="rospo developers",
    maintainer_email="rospo@example.org",
    description="Decentralized estimator of an unknown planar load.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "agent = rospo_estimator.nodes.agent:main",
            "bridge = rospo_estimator.nodes.bridge:main",
            "platform_sim = rospo_estimator.nodes.platform_sim:main",
            "link = rospo_estimator.nodes.link:main",
        ],
    },
)
