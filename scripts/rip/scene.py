"""The arm and the pendulum drawn in 3-D (matplotlib, no display): the frames of the swing-up
animation and of the learning environment's render()."""

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D


def pendulum_points(theta1, theta2, l1, l2):
    """Arm tip and pendulum tip in 3-D: the arm turns in the horizontal plane, the pendulum in
    the vertical plane normal to the arm (theta2 = 0 up)."""
    tip = np.array([l1 * np.cos(theta1), l1 * np.sin(theta1), 0.0])
    tangent = np.array([-np.sin(theta1), np.cos(theta1), 0.0])
    end = tip + l2 * (np.sin(theta2) * tangent + np.array([0.0, 0.0, np.cos(theta2)]))
    return tip, end


class Scene:
    """One figure; draw() moves the links to an arm angle and a pendulum angle (rad) and writes
    a caption; rgb() is the frame as an (height, width, 3) uint8 array. Frames come every
    frame_period seconds; the trace shows the pendulum tip over the last trace_seconds."""

    def __init__(self, l1=0.16, l2=0.16, frame_period=0.04, trace_seconds=1.0, size=6.0, dpi=80):
        self.l1, self.l2, self.dpi = l1, l2, dpi
        self.trace_length = max(1, int(round(trace_seconds / frame_period)))
        reach = 1.15 * (l1 + l2)
        self.figure = Figure(figsize=(size, size), dpi=dpi)
        # the caption above, the legend below, the axes and their labels in between
        ax = self.figure.add_axes((0.04, 0.14, 0.88, 0.74), projection="3d")
        ax.set_xlim(-reach, reach)
        ax.set_ylim(-reach, reach)
        ax.set_zlim(-1.1 * l2, 1.1 * l2)
        ax.set_box_aspect((1, 1, 1.1 * l2 / reach), zoom=0.9)
        ax.set_xlabel("x (m)", fontsize=10)
        ax.set_ylabel("y (m)", fontsize=10)
        ax.set_zlabel("z (m)", fontsize=10)
        ax.tick_params(labelsize=8)
        ax.plot([0, 0], [0, 0], [-1.1 * l2, 0], color="0.4", lw=4)  # the motor column
        self.arm, = ax.plot([], [], [], color="C0", lw=4)
        self.pendulum, = ax.plot([], [], [], color="C3", lw=3, marker="o", markevery=[1], markersize=6)
        self.trace, = ax.plot([], [], [], color="C3", lw=0.8, alpha=0.5)
        self.figure.legend(handles=[Line2D([], [], color="0.4", lw=4, label="motor"),
                                    Line2D([], [], color="C0", lw=4, label="arm (theta1)"),
                                    Line2D([], [], color="C3", lw=3, label="pendulum (theta2, 0 = up)"),
                                    Line2D([], [], color="C3", lw=0.8, alpha=0.5,
                                           label=f"pendulum tip, last {trace_seconds:g} s")],
                           loc="lower center", ncol=2, fontsize=10, frameon=False)
        self.caption = self.figure.text(0.04, 0.97, "", va="top", fontsize=12)
        self.ends = []

    def draw(self, theta1, theta2, caption=""):
        tip, end = pendulum_points(theta1, theta2, self.l1, self.l2)
        self.arm.set_data_3d([0, tip[0]], [0, tip[1]], [0, 0])
        self.pendulum.set_data_3d([tip[0], end[0]], [tip[1], end[1]], [tip[2], end[2]])
        self.ends = (self.ends + [end])[-self.trace_length:]
        e = np.array(self.ends)
        self.trace.set_data_3d(e[:, 0], e[:, 1], e[:, 2])
        self.caption.set_text(caption)
        return self.arm, self.pendulum, self.trace, self.caption

    def clear_trace(self):
        self.ends = []

    def rgb(self):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = self.figure.canvas if isinstance(self.figure.canvas, FigureCanvasAgg) else \
            FigureCanvasAgg(self.figure)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()
