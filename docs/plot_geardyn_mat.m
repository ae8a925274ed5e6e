% plot_geardyn_mat.m -- load a geardyn MAT-file (written with --mat) and plot it.
%
%   geardyn simulate --omega 1.05 --set b=0.35 --mat run.mat
%   geardyn bifurcation --start 0.1 --stop 3.1 --num 301 --direction up --mat bif.mat
%
% then, in MATLAB:   plot_geardyn_mat('run.mat')   or   plot_geardyn_mat('bif.mat')
%
% Arrays keep the Dataset's dimension order (dims.<name> lists it): x is [n_pair x n_tau],
% poincare_x of a sweep is [n_direction x n_omega x n_pair x n_sample]. Strings (pair,
% motion, direction) are cell arrays of char. units.<name> is each variable's unit.
function plot_geardyn_mat(file)
    S = load(file);
    um = S.attrs.units_um_per_b;                 % micrometres per unit of x (b_c in um)
    pairs = S.pair;                              % cell array: {'12', '13', '14'}
    if isfield(S, 'tau')                          % a single run (geardyn simulate)
        j = 1;                                   % first mesh
        t = S.tau / S.attrs.scale_omega_n;       % s
        subplot(2, 2, [1 3]);
        plot(S.x(j, :), S.v(j, :), 'k-', S.poincare_x(j, :), S.poincare_v(j, :), 'ro');
        xlabel(sprintf('x_{%s}', pairs{j})); ylabel(sprintf('dx_{%s}/d\\tau', pairs{j}));
        title(sprintf('\\omega = %.4g: %s', S.attrs.omega, S.motion{j}));
        subplot(2, 2, 2); plot(t * 1e3, S.x(j, :) * um);
        xlabel('t (ms)'); ylabel(sprintf('x_{%s} (\\mum)', pairs{j}));
        subplot(2, 2, 4); plot(t * 1e3, S.kv(j, :));
        xlabel('t (ms)'); ylabel(['K_v (' S.units.kv ')']);
    else                                         % a sweep (geardyn bifurcation)
        p = S.attrs.parameter;                   % 'omega'
        w = S.(p);                               % swept values
        d = 1;                                   % first direction (S.direction{1})
        P = squeeze(S.poincare_x(d, :, 1, :));   % [n_omega x n_sample], mesh 1
        rpm = w * S.attrs.units_rpm_per_omega;   % input speed in rpm (NaN without teeth)
        subplot(2, 1, 1);
        plot(repmat(w(:), 1, size(P, 2)), P, 'k.', 'MarkerSize', 3);
        xlabel(['\' p]); ylabel(sprintf('x_{%s} at \\sigma_n', pairs{1}));
        title(sprintf('sweep %s; %.0f-%.0f rpm of gear %s', S.direction{d}, min(rpm), max(rpm), ...
                      S.attrs.units_rpm_gear));
        subplot(2, 1, 2);
        plot(w, squeeze(S.kv_max(d, :, :)));
        xlabel(['\' p]); ylabel('K_{vmax}'); legend(pairs);
    end
end
