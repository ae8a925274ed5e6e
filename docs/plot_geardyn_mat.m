% plot_geardyn_mat.m -- load a geardyn MAT-file (written with --mat) and plot it.
%
%   geardyn simulate --omega 1.05 --set b=0.35 --mat run.mat
%   geardyn bifurcation --start 0.1 --stop 3.1 --num 301 --direction up --mat bif.mat
%   geardyn map --x-range 0.1 3.1 61 --y-range 0 1 11 -o map.zarr --mat map.mat
%
% then, in MATLAB or GNU Octave:
%
%   plot_geardyn_mat('run.mat')                % a figure window
%   plot_geardyn_mat('bif.mat', 'bif.png')     % no window: the figure is written to bif.png
%
% Arrays keep the Dataset's dimension order (dims.<name> lists it): x is [n_pair x n_tau],
% poincare_x of a sweep is [n_direction x n_omega x n_pair x n_sample], kv_max of a map
% [n_direction x n_y x n_x x n_pair]. Strings (pair, motion, direction) are cell arrays of
% char. units.<name> is each variable's unit. Checked with GNU Octave 7.3 (docs/matlab.md).
function plot_geardyn_mat(file, out)
    S = load(file);
    if nargin < 2
        out = '';
    end
    if isempty(out)
        fig = figure();
    else
        fig = figure('visible', 'off');
    end
    if isfield(S.attrs, 'units_um_per_b')        % micrometres per unit of x (b_c in um), the CLI's --mat
        um = S.attrs.units_um_per_b;
    elseif isfield(S.attrs, 'phys_nominal_length')   % geardyn.matlab.write_mat from Python: b_c in m
        um = S.attrs.phys_nominal_length * 1e6;
    else
        um = NaN;
    end
    pairs = S.pair;                              % cell array: {'12', '13', '14'}
    if ~iscell(pairs)
        pairs = cellstr(pairs);
    end
    if isfield(S, 'tau')                         % a single run (geardyn simulate)
        j = 1;                                   % first mesh
        t = S.tau / S.attrs.scale_omega_n;       % s
        motion = S.motion;
        if iscell(motion)
            motion = motion{j};
        end
        subplot(2, 2, [1 3]);
        plot(S.x(j, :), S.v(j, :), 'k-', S.poincare_x(j, :), S.poincare_v(j, :), 'ro');
        xlabel(sprintf('x_{%s}', pairs{j})); ylabel(sprintf('dx_{%s}/d\\tau', pairs{j}));
        title(sprintf('\\omega = %.4g: %s', S.attrs.omega, motion));
        subplot(2, 2, 2); plot(t * 1e3, S.x(j, :) * um);
        xlabel('t (ms)'); ylabel(sprintf('x_{%s} (\\mum)', pairs{j}));
        subplot(2, 2, 4); plot(t * 1e3, S.kv(j, :));
        xlabel('t (ms)'); ylabel('K_v');
    elseif isfield(S.attrs, 'x_parameter')       % a parameter map (geardyn map)
        xp = S.attrs.x_parameter; yp = S.attrs.y_parameter;
        xs = S.(xp); ys = S.(yp);
        d = 1;                                   % first direction
        K = reshape(S.kv_max(d, :, :, 1), numel(ys), numel(xs));   % [n_y x n_x], mesh 1
        imagesc(xs, ys, K); set(gca, 'YDir', 'normal'); colorbar();
        xlabel(axis_label(xp)); ylabel(axis_label(yp));
        title(sprintf('K_{vmax}, mesh %s, sweep %s', pairs{1}, S.direction{d}));
    elseif isfield(S.attrs, 'parameter') && isfield(S, 'poincare_x')   % a sweep (geardyn bifurcation)
        p = S.attrs.parameter;                   % 'omega'
        w = S.(p);                               % swept values
        n = numel(w);
        span = [min(w) max(w)] + [-1 1] * max(0.02 * (max(w) - min(w)), 0.5 * (n == 1));
        d = 1;                                   % first direction (S.direction{1})
        P = reshape(S.poincare_x(d, :, 1, :), n, []);   % [n_omega x n_sample], mesh 1
        K = reshape(S.kv_max(d, :, :), n, []);          % [n_omega x n_pair]
        subplot(2, 1, 1);
        plot(repmat(w(:), 1, size(P, 2)), P, 'k.', 'MarkerSize', 4);
        xlim(span);
        xlabel(axis_label(p)); ylabel(sprintf('x_{%s} at \\sigma_n', pairs{1}));
        if strcmp(p, 'omega') && isfield(S.attrs, 'units_rpm_per_omega') && isfinite(S.attrs.units_rpm_per_omega)
            rpm = w * S.attrs.units_rpm_per_omega;   % speed of gear units_rpm_gear in rpm
            title(sprintf('sweep %s; %.0f-%.0f rpm of gear %s', S.direction{d}, min(rpm), max(rpm), ...
                          S.attrs.units_rpm_gear));
        else
            title(sprintf('sweep %s', S.direction{d}));
        end
        subplot(2, 1, 2);
        plot(w(:), K);
        xlim(span);
        xlabel(axis_label(p)); ylabel('K_{vmax}'); legend(pairs, 'location', 'eastoutside');
    else
        error('plot_geardyn_mat:kind', '%s holds no simulate, bifurcation or map result', file);
    end
    if ~isempty(out)
        print(fig, out, '-dpng', '-r120');
        close(fig);
    end
end

function s = axis_label(name)
    % a parameter name as an axis label: omega as the Greek letter
    if strcmp(name, 'omega')
        s = '\omega';
    else
        s = name;
    end
end
